# @package _global_
# The paper's full sizes (section 4): GA population 200 x 50 generations on 10 s of road
# (already the default for the suspension half).
{}
