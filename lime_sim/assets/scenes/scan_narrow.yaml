# Scanning study, rooms: a hallway office 2 m wide; the target is an armchair standing in it, 0.45 m from a wall.
name: scan_narrow
rooms:
  - {name: hallway, type: hallway, footprint: [0, 0, 7.5, 2.0], height: 2.6, floor_color: light grey, wall_color: white}
objects:
  - {name: desk, category: desk, color: white, placement: wall, room: hallway, wall: west, along: 1.0}
  - {name: office chair, category: chair, color: black, position: [1.1, 1.0], yaw: 180}
  - {name: bookshelf, category: shelf, color: wood, placement: wall, room: hallway, wall: north, along: 6.4}
  - {name: green plant, category: plant, color: brown, position: [7.1, 0.35]}
  - {name: blue armchair, category: armchair, color: blue, position: [3.8, 0.9], yaw: 90}
robots:
  - {name: spot, robot: legged_arm, pose: [5.8, 1.0, 180]}
