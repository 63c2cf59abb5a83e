# PyBullet world (DIRECT mode). Two exceptions per episode are injected from the seed.
reach_m: 1.5
inject_exceptions: true
gui: false
