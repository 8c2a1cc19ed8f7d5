"""The Zenoh transport: the schema host and the runtime service, their sessions, dispatch,
publishers, queries and the tree queryable."""
