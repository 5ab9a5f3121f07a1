// dem_solver: standalone 2-D discrete-element elastodynamics with brittle cohesive links (Delaplace type), or
// a participant of a coupled run.
//
// Advances M ü = F − K u (lumped particle masses M, link stiffness K of a triangular lattice or a calibrated
// Voronoi packing, point force F spread on the particles around it) with explicit central differences
// (DESIGN §3); links past their critical strain break for good. Records the receivers, the energies and the
// broken links, and writes DIR/seismograms.h5, DIR/receivers/NAME.csv, DIR/energy.h5/.csv,
// DIR/broken_links.h5/.csv and, with [snapshots], DIR/snapshots.h5 + DIR/snapshots.xdmf (ParaView).
//
//   build/bin/dem_solver configs/lamb_dem.toml --output results/lamb_dem

#include "cosim/dem/dem_cli.hpp"

int main(int argc, char** argv) { return cosim::dem::dem_solver_main(argc, argv); }
