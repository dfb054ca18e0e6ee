"""Controllers: pure functions of (state, measurement, reference) -> pulse width."""
