# Bath preparation (paper Table I, task 5): soap bottle and cloth onto the faucet.
name: bath
title: Bath Prep.
goals:
  - {child: SoapBottle, relation: "on", parent: Faucet}
  - {child: Cloth, relation: "on", parent: Faucet}
rooms: [Kitchen, LivingRoom, Bedroom, Bathroom]
placement:
  Faucet: Bathroom
  SoapBottle: Bathroom
  Cloth: Bedroom
scene_count: 6
