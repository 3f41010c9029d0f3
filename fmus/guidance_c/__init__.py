"""GuidanceC.fmu / GuidanceC3.fmu: a second guidance computer written in C (FMI 2.0 and FMI 3.0).

``guidance_law.c`` (the law), ``gc_fmu.c`` (the FMU part both FMI versions share), the thin adapters
``guidance_c.c`` (FMI 2.0) and ``guidance_c3.c`` (FMI 3.0), built by :func:`boostsim.build_c.build_c_fmu` /
:func:`boostsim.build_c.build_c3_fmu`; ``make_table.py`` (results CSV -> ``ssp/guidance_c_table.ssv``).
Not embedded in the Python FMUs.
"""
