#include "colmap_ext/exe/cli.h"

int main(int argc, char** argv) { return dpface::RunCli(argc, argv); }
