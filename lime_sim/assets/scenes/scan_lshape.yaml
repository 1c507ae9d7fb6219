# Scanning study, rooms: an L-shaped lounge (two rooms joined by a 3 m opening); the target is an armchair near the
# inner corner, with a desk beside the opening.
name: scan_lshape
rooms:
  - {name: lounge, type: living_room, footprint: [0, 0, 7, 3.5], height: 2.6, floor_color: wood, wall_color: cream}
  - {name: nook, type: living_room, footprint: [0, 3.5, 3.5, 7], height: 2.6, floor_color: wood, wall_color: cream}
doors:
  - {rooms: [lounge, nook], at: [1.8, 3.5], width: 3.0, height: 2.3}
objects:
  - {name: grey sofa, category: sofa, color: grey, placement: wall, room: lounge, wall: south, along: 4.5}
  - {name: coffee table, category: coffee table, color: dark wood, position: [4.5, 1.5], yaw: 90}
  - {name: tv stand, category: tv stand, color: black, placement: wall, room: lounge, wall: east, along: 1.8}
  - {name: floor lamp, category: floor lamp, color: white, position: [6.6, 3.1]}
  - {name: green armchair, category: armchair, color: green, position: [2.7, 2.6], yaw: -135}
  - {name: reading desk, category: desk, color: wood, placement: wall, room: nook, wall: west, along: 1.9}
  - {name: desk chair, category: chair, color: black, position: [1.0, 5.4], yaw: 180}
  - {name: bookshelf, category: shelf, color: white, placement: wall, room: nook, wall: north, along: 2.4}
  - {name: plant, category: plant, color: orange, position: [0.4, 0.4]}
robots:
  - {name: spot, robot: legged_arm, pose: [1.2, 1.5, 0]}
