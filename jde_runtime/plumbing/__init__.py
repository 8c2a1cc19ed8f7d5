"""Process plumbing: logging and signals, real-time priority, atomic files, memory trimming."""
