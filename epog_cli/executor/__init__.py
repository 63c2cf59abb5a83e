"""The PyBullet executor (DESIGN.md §7): the true world, actions, motion exceptions from geometry,
observations and exception injection.

pybullet is imported only inside this package, and lazily (by :mod:`.world` and :mod:`.bodies`),
so ``import epog_cli.executor.config`` or ``.observe`` stays light.
"""
