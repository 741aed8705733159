"""The camera table's columns as the compiled kernels read them (one row per camera; built by
`occplan.tracking.likelihood.camera_table`). TLO, THI: the part [t_lo, t_hi] of each sight line
c + t (x - c) the people can block (issue 13)."""

CX, CY, COS, SIN, FOCAL, SPOS, STHETA, SREAD, PDET, TLO, THI = range(11)
