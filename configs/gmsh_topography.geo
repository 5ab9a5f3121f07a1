// Gmsh geometry of configs/gmsh_topography.toml: a 1200 m x 600 m block under a sinusoidal free surface
// z = A sin(2 pi x / lambda), meshed with quadrangles of order 2 (9-node, curved along the surface).
//   gmsh -2 configs/gmsh_topography.geo -format msh41 -o configs/gmsh_topography.msh
// (add -bin for a binary file; sem_solver reads both). Units: m. Gmsh's (x, y) are the SEM's (x, z), z up.
L = 1200;      // width
D = 600;       // depth of the flat bottom below z = 0
A = 30;        // amplitude of the topography
lambda = 400;  // its wavelength
h = 40;        // element size
n = 48;        // spline points along the surface

Point(1) = {0, -D, 0, h};
Point(2) = {L, -D, 0, h};
For i In {0:n}
  x = L - i * L / n;
  Point(10 + i) = {x, A * Sin(2 * Pi * x / lambda), 0, h};
EndFor
Line(1) = {1, 2};             // bottom
Line(2) = {2, 10};            // right side
Spline(3) = {10:10 + n};      // the free surface, right to left
Line(4) = {10 + n, 1};        // left side
Curve Loop(1) = {1, 2, 3, 4}; // counter-clockwise: elements come out counter-clockwise
Plane Surface(1) = {1};

// Structured quadrangles (40 m): 30 along the surface and the bottom, 15 down the sides. (An unstructured
// full-quad mesh, Mesh.RecombinationAlgorithm = 3, reads as well, but Gmsh 4.8 leaves a few poorly shaped
// elements in it that cut the stable time step tenfold.)
Transfinite Curve{1, 3} = L / h + 1;
Transfinite Curve{2, 4} = D / h + 1;
Transfinite Surface{1};
Recombine Surface{1};
Mesh.ElementOrder = 2;           // 9-node quadrangles, edge nodes on the spline
Mesh.SecondOrderIncomplete = 0;
Mesh.MshFileVersion = 4.1;

Physical Curve("absorbing") = {1, 2, 4};
Physical Curve("free_surface") = {3};
Physical Surface("medium") = {1};
