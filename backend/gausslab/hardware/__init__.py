"""Instrument drivers over injected transports, and the station that groups them.

Open a station with ``Station.from_descriptor(path_or_dict)`` (see
:mod:`gausslab.hardware.station`); catch ``InstrumentError`` for any hardware fault.
"""
