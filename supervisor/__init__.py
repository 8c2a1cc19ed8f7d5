"""A process supervisor: starts, restarts and stops child processes (forked by a zygote or
spawned), relays their output. It knows no Zenoh and no application."""
