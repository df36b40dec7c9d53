// A plugin built for another plugin ABI: lodgraph must refuse it.
#undef LODGRAPH_PLUGIN_ABI
#define LODGRAPH_PLUGIN_ABI 999
#include "lodgraph/plugin.hpp"

static void registerNothing(lodgraph::NodeRegistry&) {}
LODGRAPH_PLUGIN(registerNothing)
