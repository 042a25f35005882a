% What a description shows: the qualitative properties of each state.
#show holds/2.
