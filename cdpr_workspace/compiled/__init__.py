"""The compiled machinery only: numba kernels with their on-disk cache and the
ahead-of-time module (jit), numba's thread pool (threads).  No physics here;
every other layer imports it, it imports none of them."""
