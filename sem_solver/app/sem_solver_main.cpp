// sem_solver: standalone 2-D P-SV spectral-element elastodynamics, or a participant of a coupled run.
//
// Advances M ü + C_abs u̇ + K u = F (lumped GLL mass M, matrix-free stiffness K, Stacey damping C_abs,
// point force F) with explicit central differences (DESIGN §3), records the receivers and the energy, and
// writes DIR/seismograms.h5, DIR/receivers/NAME.csv, DIR/energy.h5 and DIR/energy.csv.
//
//   build/bin/sem_solver configs/lamb_sem.toml --output results/lamb_sem

#include "cosim/sem/sem_cli.hpp"

int main(int argc, char** argv) { return cosim::sem::sem_solver_main(argc, argv); }
