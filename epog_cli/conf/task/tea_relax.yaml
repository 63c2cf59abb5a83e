# Tea making and relaxation (paper Table I, task 4): kettle onto a counter top, cup onto the
# dining table, remote onto the sofa.
name: tea_relax
title: Tea Making & Relax.
goals:
  - {child: Kettle, relation: "on", parent: CounterTop}
  - {child: Cup, relation: "on", parent: DiningTable}
  - {child: RemoteControl, relation: "on", parent: Sofa}
rooms: [Kitchen, LivingRoom, Bedroom, Bathroom]
placement:
  Kettle: Kitchen
  Cup: Kitchen
  DiningTable: LivingRoom
  RemoteControl: LivingRoom
  Sofa: LivingRoom
scene_count: 10
