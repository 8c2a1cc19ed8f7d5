"""The framework's core model, free of any transport: schema states and kinds, the schema API and
its lifecycle, the hierarchy and arbitration, lockstep and the period grid, schema time."""
