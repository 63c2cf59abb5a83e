# Movie and snack preparation (paper Table I, task 3): remote onto the sofa, bread onto a plate
# and the plate onto the dining table.
name: movie_snack
title: Movie and Snack Prep.
goals:
  - {child: RemoteControl, relation: "on", parent: Sofa}
  - {child: Bread, relation: "on", parent: Plate}
  - {child: Plate, relation: "on", parent: DiningTable}
rooms: [Kitchen, LivingRoom, Bedroom, Bathroom]
placement:
  Sofa: LivingRoom
  DiningTable: LivingRoom
  RemoteControl: LivingRoom
  Plate: Kitchen
  Bread: Kitchen
scene_count: 10
