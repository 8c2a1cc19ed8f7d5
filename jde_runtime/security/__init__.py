"""Security: the router's ACL, credentials, process identity and vouching, service ownership,
signed messages and sensor data, TLS and exposure checks."""
