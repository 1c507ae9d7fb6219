# Scanning study (issue 15): six scanned meshes on the floor, 2.5–3 m apart.
name: scan_floor
rooms:
  - {name: hall, type: living_room, footprint: [0, 0, 9, 7], height: 2.6, floor_color: wood, wall_color: cream}
objects:
  - {name: teddy bear, category: teddy bear, color: pink, position: [1.8, 2.0], yaw: 30}
  - {name: rubber duck, category: rubber duck, color: yellow, position: [4.5, 2.0], yaw: 120}
  - {name: bunny, category: bunny, color: pink, position: [7.2, 2.0], yaw: 200}
  - {name: scanned mug, category: scanned mug, color: white, position: [1.8, 5.0], yaw: 0}
  - {name: soccer ball, category: soccer ball, color: white, position: [4.5, 5.0], yaw: 0}
  - {name: toy brick, category: toy brick, color: yellow, position: [7.2, 5.0], yaw: 45}
robots:
  - {name: spot, robot: legged_arm, pose: [4.5, 3.5, 0]}
