# Two rooms joined by a door: a living room and a kitchen.
name: two_rooms
rooms:
  - {name: living room, type: living_room, footprint: [0, 0, 5, 4.5], height: 2.7, floor_color: wood}
  - {name: kitchen, type: kitchen, footprint: [5, 0, 9, 4.5], height: 2.7, floor_color: light grey, wall_color: white}
doors:
  - {rooms: [living room, kitchen], at: [5.0, 2.0], width: 1.0, height: 2.1}
objects:
  - {name: blue sofa, category: sofa, color: blue, placement: wall, room: living room, wall: south, along: 2.5}
  - {name: coffee table, category: coffee table, color: dark wood, position: [2.5, 1.9], yaw: 90}
  - {name: rubber duck, category: rubber duck, color: yellow, placement: top, support: coffee table, position: [0.0, 0.2]}
  - {name: black tv stand, category: tv stand, color: black, placement: wall, room: living room, wall: north, along: 2.5}
  - {name: tv, category: tv, color: black, placement: top, support: black tv stand, position: [0.0, 0.0]}
  - {name: green plant, category: plant, color: orange, position: [0.5, 4.0]}
  - {name: white counter, category: counter, color: white, placement: wall, room: kitchen, wall: east, along: 2.4}
  - {name: red bowl, category: bowl, color: red, placement: top, support: white counter, position: [0.0, 0.5]}
  - {name: apple, category: apple, color: green, placement: top, support: white counter, position: [0.05, -0.3]}
  - {name: silver fridge, category: fridge, color: silver, placement: wall, room: kitchen, wall: north, along: 3.4}
  - {name: dining table, category: dining table, color: wood, position: [6.8, 2.2]}
  - {name: chair, category: chair, color: black, position: [6.0, 2.2]}
  - {name: bunny, category: bunny, color: white, placement: top, support: dining table, position: [0.0, 0.3]}
robots:
  - {name: spot, robot: legged_arm, pose: [1.2, 2.2, 0]}
