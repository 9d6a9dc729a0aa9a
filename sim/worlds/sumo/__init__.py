"""The SUMO backend: generated or file networks run through libsumo (see ``world.py``).

Modules: ``netgen`` (plain XML -> netconvert, cached), ``signals`` (fixed-time program),
``demand`` (vTypes, flows, person flows), ``topology`` (the junction's movements),
``roadmap`` (RoadMap), ``snapshot`` (subscription results -> Snapshot), ``world`` (SumoWorld).
Import ``sim.worlds.sumo.world`` explicitly: this package does not import libsumo on its own.
"""
