# Breakfast preparation (paper Table I, task 1): fruit, bread and fork onto the plate, the plate
# onto the dining table. Filter (DESIGN.md §5): these categories start in the rooms below.
name: breakfast
title: Breakfast Prep.
goals:
  - {child: Apple, relation: "on", parent: Plate}
  - {child: Bread, relation: "on", parent: Plate}
  - {child: Fork, relation: "on", parent: Plate}
  - {child: Plate, relation: "on", parent: DiningTable}
rooms: [Kitchen, LivingRoom, Bedroom, Bathroom]
placement:
  Apple: Kitchen
  Bread: Kitchen
  Plate: Kitchen
  Fork: Kitchen
  DiningTable: LivingRoom
scene_count: 10
