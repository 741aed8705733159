"""The world as given and as simulated: the room (schema, loading, validation), import from CAD
files, the camera model (eqs. 1-2), visibility (4.3), the people's and the object's motion (4.1, 5)
and the simulated world (measurements and their occlusion causes).

May import: the base layer (`occplan.errors`, `occplan.seeding`, `occplan.prior_spec`) only.
"""
