"""What ``models/generate_models.py`` is made of, by what it generates:
:mod:`pieces` (shapes, inertia, SDFormat), :mod:`robot`, :mod:`fixtures`
(table, bin, floor), :mod:`objects` (the 13 recipes) and :mod:`readme`.
Imported by that script only (it puts ``models/`` on the path for
``dimensions``); not part of the installed package."""
