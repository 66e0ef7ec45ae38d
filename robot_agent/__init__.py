"""Robot brains (CPFA, GCFA, GCFA+), their bounded memory and motion primitives; the robot process."""
