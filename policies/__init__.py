"""RLModules: ARBoids, its benchmarks and the scripted pool members."""
