# Scanning study (issue 15): six scanned meshes on tables, two per table, 0.8 m apart.
name: scan_table
rooms:
  - {name: hall, type: living_room, footprint: [0, 0, 9, 7], height: 2.6, floor_color: beige, wall_color: cream}
objects:
  - {name: table a, category: dining table, color: wood, position: [2.2, 2.2], yaw: 0}
  - {name: table b, category: dining table, color: dark wood, position: [6.6, 2.2], yaw: 0}
  - {name: table c, category: dining table, color: white, position: [4.4, 5.0], yaw: 0}
  - {name: teddy bear, category: teddy bear, color: brown, placement: top, support: table a, position: [0.0, -0.4]}
  - {name: rubber duck, category: rubber duck, color: yellow, placement: top, support: table a, position: [0.0, 0.4]}
  - {name: bunny, category: bunny, color: white, placement: top, support: table b, position: [0.0, -0.4]}
  - {name: scanned mug, category: scanned mug, color: blue, placement: top, support: table b, position: [0.0, 0.4]}
  - {name: soccer ball, category: soccer ball, color: white, placement: top, support: table c, position: [0.0, -0.4]}
  - {name: toy brick, category: toy brick, color: red, placement: top, support: table c, position: [0.0, 0.4]}
robots:
  - {name: spot, robot: legged_arm, pose: [4.4, 0.9, 90]}
