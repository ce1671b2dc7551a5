# Appends firmware/python/phomo_init_tail.py to the phomo/__init__.py lcm-gen wrote (TAIL,
# INIT), once: lcm-gen keeps a package's existing __init__.py and adds its imports to it.
file(READ "${TAIL}" tail)
file(READ "${INIT}" init)
string(FIND "${init}" "appended by phomo's build" at)
if(at EQUAL -1)
  file(APPEND "${INIT}" "${tail}")
endif()
