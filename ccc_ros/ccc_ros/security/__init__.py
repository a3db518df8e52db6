"""Message validation and authentication of V2V data (IEEE 1609.2 in spirit)."""
