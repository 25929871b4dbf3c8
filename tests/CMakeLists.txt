# tests: one folder per module
