# Scanning, val rooms: a dining room and a study joined by a 2.4 m opening; the target desk stands beside the
# opening, the study's chair and lamp round it.
name: scanval_opening
rooms:
  - {name: dining, type: living_room, footprint: [0, 0, 5.0, 4.0], height: 2.7, floor_color: wood, wall_color: cream}
  - {name: study, type: office, footprint: [5.0, 0.5, 9.0, 4.0], height: 2.7, floor_color: wood, wall_color: white}
doors:
  - {rooms: [dining, study], at: [5.0, 2.4], width: 2.4, height: 2.3}
objects:
  - {name: dining table, category: dining table, color: dark wood, position: [2.2, 2.0], yaw: 0}
  - {name: chair a, category: chair, color: black, position: [1.3, 2.0], yaw: 0}
  - {name: chair b, category: chair, color: black, position: [3.1, 2.0], yaw: 180}
  - {name: plant, category: plant, color: orange, position: [4.5, 0.5]}
  - {name: oak desk, category: desk, color: wood, position: [6.6, 1.4], yaw: 0}
  - {name: study chair, category: chair, color: blue, position: [7.3, 1.5], yaw: 180}
  - {name: reading lamp, category: floor lamp, color: white, position: [5.6, 0.9]}
  - {name: tall shelf, category: shelf, color: white, placement: wall, room: study, wall: east, along: 2.6}
robots:
  - {name: spot, robot: legged_arm, pose: [1.0, 0.8, 0]}
