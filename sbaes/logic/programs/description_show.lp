% Read a description.lp back: its start and end atoms.
#show start/1.
#show end/1.
