"""The JDE runtime: schemas as processes, states, hierarchy and action selection over Zenoh."""
