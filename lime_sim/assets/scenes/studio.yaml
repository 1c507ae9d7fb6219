# A one-room studio: the smallest scene that shows the format.
# Coordinates in metres, world z up; yaw in degrees. Objects face along their local +x.
name: studio
rooms:
  - {name: studio, type: studio, footprint: [0, 0, 6, 5], height: 2.6, floor_color: beige, wall_color: cream}
objects:
  - {name: grey sofa, category: sofa, color: grey, placement: wall, room: studio, wall: north, along: 3.0}
  - {name: coffee table, category: coffee table, color: dark wood, position: [3.0, 3.2], yaw: 0}
  - {name: red mug, category: mug, color: red, placement: top, support: coffee table, position: [0.1, -0.25]}
  - {name: teddy bear, category: teddy bear, color: brown, placement: top, support: coffee table, position: [0.0, 0.25]}
  - {name: bookshelf, category: shelf, color: dark wood, placement: wall, room: studio, wall: west, along: 1.2}
  - {name: blue book, category: book, color: blue, placement: top, support: bookshelf, position: [0.0, 0.1]}
  - {name: white bed, category: bed, color: white, placement: wall, room: studio, wall: east, along: 1.4}
  - {name: dining table, category: dining table, color: wood, position: [1.6, 3.6], yaw: 90}
  - {name: green bottle, category: bottle, color: green, placement: top, support: dining table, position: [0.2, 0.1]}
  - {name: yellow lamp, category: floor lamp, color: yellow, position: [5.5, 4.5]}
robots:
  - {name: spot, robot: legged_arm, pose: [3.0, 1.2, 90]}
