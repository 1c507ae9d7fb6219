# Scanning study (issue 15): six scanned meshes, each on top of a free-standing cabinet (a 0.9 m shelf unit).
name: scan_cabinet
rooms:
  - {name: hall, type: living_room, footprint: [0, 0, 9, 7], height: 2.6, floor_color: grey, wall_color: white}
objects:
  - {name: cabinet a, category: cabinet, color: wood, position: [1.8, 2.0], yaw: 0}
  - {name: cabinet b, category: cabinet, color: dark wood, position: [4.5, 2.0], yaw: 0}
  - {name: cabinet c, category: cabinet, color: white, position: [7.2, 2.0], yaw: 0}
  - {name: cabinet d, category: cabinet, color: grey, position: [1.8, 5.0], yaw: 0}
  - {name: cabinet e, category: cabinet, color: black, position: [4.5, 5.0], yaw: 0}
  - {name: cabinet f, category: cabinet, color: wood, position: [7.2, 5.0], yaw: 0}
  - {name: teddy bear, category: teddy bear, color: beige, placement: top, support: cabinet a, position: [0.0, 0.0]}
  - {name: rubber duck, category: rubber duck, color: yellow, placement: top, support: cabinet b, position: [0.0, 0.0]}
  - {name: bunny, category: bunny, color: grey, placement: top, support: cabinet c, position: [0.0, 0.0]}
  - {name: scanned mug, category: scanned mug, color: red, placement: top, support: cabinet d, position: [0.0, 0.0]}
  - {name: soccer ball, category: soccer ball, color: white, placement: top, support: cabinet e, position: [0.0, 0.0]}
  - {name: toy brick, category: toy brick, color: blue, placement: top, support: cabinet f, position: [0.0, 0.0]}
robots:
  - {name: spot, robot: legged_arm, pose: [4.5, 3.5, 0]}
