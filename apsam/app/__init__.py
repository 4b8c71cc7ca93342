"""The application: the ``apsam`` command line and the drivers that tie the three packages
together (reproduce and report, adaptive sweeps and studies, validation, calibration).

The only part of ``apsam`` that imports :mod:`emt` and :mod:`sweep`; the numerics below it
(``apsam.response``, ``apsam.assess``, ...) work on data alone.
"""
