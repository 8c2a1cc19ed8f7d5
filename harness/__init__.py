"""Rigs that run the stack for the tests and the benchmarks (both import this package, which
sits above every other: it may import the framework, the simulator, the schemas and the
services): child processes that are always cleaned up, the multi-process stack with an
operator-side client, the in-process lockstep loop, an observer of states and motors, and toy
schemas for the runtime's own tests."""
