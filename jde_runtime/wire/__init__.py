"""Key expressions and message types: what travels between processes, and how it is checked."""
