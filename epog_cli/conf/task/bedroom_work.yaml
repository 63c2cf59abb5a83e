# Bedroom work (paper Table I, task 2): gather the work things on the desk.
name: bedroom_work
title: Bedroom Work
goals:
  - {child: AlarmClock, relation: "on", parent: Desk}
  - {child: CD, relation: "on", parent: Desk}
  - {child: Laptop, relation: "on", parent: Desk}
  - {child: Pencil, relation: "on", parent: Desk}
rooms: [Kitchen, LivingRoom, Bedroom, Bathroom]
placement:
  AlarmClock: Bedroom
  CD: Bedroom
  Desk: Bedroom
  Pencil: Bedroom
  Laptop: LivingRoom
scene_count: 10
