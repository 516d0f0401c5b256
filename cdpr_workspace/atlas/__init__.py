"""The 3-D workspace as a stack of cross-sections: levels computed serially or
on a Dask cluster, the envelope mesh (levels), and the HDF5 atlas file with its
queries (file)."""
