"""Object dictionaries (EDS, CiA 306) of the CiA 402 drive profiles.

Data only; the files are written by :func:`hal.cia402.eds_text`.
"""

__all__: list[str] = []
