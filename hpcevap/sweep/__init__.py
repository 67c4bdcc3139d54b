"""Parameter sweeps: specs (``spec``), ranks and devices (``mpi``), the manifest and the runner."""
