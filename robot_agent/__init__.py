"""Robot brains (CPFA, GCFA), their bounded memory, motion primitives and the body firmware."""
