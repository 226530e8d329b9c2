"""SPH-DEM: weakly compressible SPH on the locally averaged Navier-Stokes equations (seed
section 2.2, Robinson, Luding & Ramaioli 2014), coupled to fesed's DEM."""
