# Scanning, val rooms (where the scan default is chosen; the study's rooms are measured once): an office crowded
# with two floor lamps, a plant, a chair and a cabinet round the target armchair.
name: scanval_office
rooms:
  - {name: office, type: office, footprint: [0, 0, 5.2, 4.2], height: 2.7, floor_color: light grey, wall_color: white}
objects:
  - {name: white desk, category: desk, color: white, placement: wall, room: office, wall: north, along: 1.4}
  - {name: black chair, category: chair, color: black, position: [1.4, 3.0], yaw: 90}
  - {name: bookshelf, category: shelf, color: dark wood, placement: wall, room: office, wall: west, along: 1.2}
  - {name: filing cabinet, category: cabinet, color: black, placement: wall, room: office, wall: east, along: 3.4}
  - {name: teal armchair, category: armchair, color: teal, position: [2.9, 1.8], yaw: 160}
  - {name: lamp left, category: floor lamp, color: white, position: [2.0, 1.2]}
  - {name: lamp right, category: floor lamp, color: black, position: [3.9, 2.6]}
  - {name: ficus, category: plant, color: orange, position: [3.6, 0.6]}
  - {name: wooden chair, category: chair, color: wood, position: [2.2, 2.6], yaw: -60}
robots:
  - {name: spot, robot: legged_arm, pose: [4.4, 1.2, 180]}
