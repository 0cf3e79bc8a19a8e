mavros_bridge: {ros__parameters: {}}
