"""The SUMO backend: generated or file networks run through libsumo (see ``world.py``).

Modules: ``netgen`` (plain XML -> netconvert, cached), ``signals`` (fixed-time program),
``demand`` (vTypes, flows, person flows), ``topology`` (the junction's movements),
``roadmap`` (RoadMap), ``snapshot`` (subscription results -> Snapshot), ``signal_heads`` (the
junction's signal heads and states), ``ego_spawn`` (the ego's route and start), ``ego_control``
(inserting, commanding and removing the ego), ``runtime`` (libsumo's process state, the command
line, ego insertion), ``world`` (SumoWorld);
for ``file`` networks ``sumocfg`` (sanitised inputs), ``egoplan`` (the ego's route),
``programs`` (signal programs), ``filedemand`` (the shift on its vTypes and demand), ``inspect``
(``scenario inspect``) and ``osm`` (``scenario from-osm``).
Import ``sim.worlds.sumo.world`` explicitly: this package does not import libsumo on its own.
"""
