# Scanning study, rooms: a bedroom crowded with three floor lamps, two chairs and an armchair; the target is a chair.
name: scan_crowded
rooms:
  - {name: bedroom, type: bedroom, footprint: [0, 0, 4.8, 4.4], height: 2.6, floor_color: wood, wall_color: cream}
objects:
  - {name: blue bed, category: bed, color: blue, placement: wall, room: bedroom, wall: north, along: 1.2}
  - {name: desk, category: desk, color: wood, placement: wall, room: bedroom, wall: east, along: 3.3}
  - {name: desk chair, category: chair, color: black, position: [3.6, 3.3], yaw: 0}
  - {name: wardrobe, category: shelf, color: white, placement: wall, room: bedroom, wall: south, along: 4.0}
  - {name: grey armchair, category: armchair, color: grey, position: [0.75, 0.8], yaw: 45}
  - {name: lamp a, category: floor lamp, color: white, position: [1.5, 1.5]}
  - {name: lamp b, category: floor lamp, color: cream, position: [3.2, 2.3]}
  - {name: lamp c, category: floor lamp, color: yellow, position: [2.3, 0.4]}
  - {name: red chair, category: chair, color: red, position: [2.5, 1.5], yaw: 20}
robots:
  - {name: spot, robot: legged_arm, pose: [3.6, 1.0, 180]}
