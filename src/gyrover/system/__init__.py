"""The live system: on-board programs and the operator station (paper Sec. 7)."""
