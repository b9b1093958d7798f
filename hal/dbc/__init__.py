"""CAN databases (.dbc) of the hal devices: the frame specification (data only, read by :mod:`hal.codecs`)."""

__all__: list[str] = []
