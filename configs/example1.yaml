# The paper's Example 1 (SPEC A1): two subpart graphs, {1, 2} with the leader pinning 1 and {3, 4}
# with no leader link. spec(H) = {0, 0.381966, 2, 2.618034}.
#
# It is a valid *mode* of a switching set, but not a valid fixed topology: followers 3 and 4 are not
# reachable from the leader, so `uuvsynth design` rejects it (exit 2) and `uuvsynth analyze` shows
# the spectrum and then says why.
schema: uuvsynth/topology/1
name: example1
followers: 4
edges: [[1, 2], [3, 4]]
leader: [1]
