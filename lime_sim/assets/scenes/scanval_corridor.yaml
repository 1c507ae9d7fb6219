# Scanning, val rooms: a corridor 2.3 m wide; the target chair stands 0.4 m from its north wall, a cabinet and a
# plant along the walls.
name: scanval_corridor
rooms:
  - {name: corridor, type: hallway, footprint: [0, 0, 8.0, 2.3], height: 2.6, floor_color: wood, wall_color: cream}
objects:
  - {name: grey cabinet, category: cabinet, color: grey, placement: wall, room: corridor, wall: south, along: 2.0}
  - {name: red chair, category: chair, color: red, position: [4.3, 1.68], yaw: -90}
  - {name: plant, category: plant, color: brown, position: [6.2, 0.4]}
  - {name: floor lamp, category: floor lamp, color: yellow, position: [7.6, 1.9]}
  - {name: shelf, category: shelf, color: white, placement: wall, room: corridor, wall: north, along: 1.0}
robots:
  - {name: spot, robot: legged_arm, pose: [1.5, 1.1, 0]}
