"""What goes where: the objects of each room kind, the receptacles they rest on and the task rules.

Drawn from ALFRED's object vocabulary (the type names of stages/world/objects.py); the lists say
where such objects plausibly go (mugs on counters and shelves, soap bars by the sink, pillows on
beds and sofas) and which objects each task type may use, following ALFRED's own task families.
"""

from __future__ import annotations

KITCHEN, LIVING, BEDROOM, BATHROOM = "kitchen", "living", "bedroom", "bathroom"
ROOM_KINDS = (KITCHEN, LIVING, BEDROOM, BATHROOM)
# ALFRED numbers its floor plans 1-30, 201-230, 301-330, 401-430; ours start at 1001, 1201, ...
SCENE_BASE = {KITCHEN: 1000, LIVING: 1200, BEDROOM: 1300, BATHROOM: 1400}

# Where each movable type may start (receptacle types). Containers are reached by opening them.
PLACES: dict[str, tuple[str, ...]] = {
    # kitchen
    "Apple": ("CounterTop", "DiningTable", "Fridge", "Microwave", "SinkBasin", "SideTable"),
    "Tomato": ("CounterTop", "DiningTable", "Fridge", "SinkBasin", "SideTable"),
    "Potato": ("CounterTop", "DiningTable", "Fridge", "Microwave", "SideTable"),
    "Lettuce": ("CounterTop", "DiningTable", "Fridge", "SideTable"),
    "Bread": ("CounterTop", "DiningTable", "SideTable"),
    "Egg": ("CounterTop", "DiningTable", "Fridge", "SinkBasin"),
    "Mug": ("CounterTop", "DiningTable", "Cabinet", "Shelf", "CoffeeMachine", "SinkBasin", "Microwave"),
    "Cup": ("CounterTop", "DiningTable", "Cabinet", "Fridge", "SinkBasin", "Shelf"),
    "Bowl": ("CounterTop", "DiningTable", "Cabinet", "Fridge", "Shelf"),
    "Plate": ("CounterTop", "DiningTable", "Cabinet", "Shelf"),
    "Pan": ("StoveBurner", "CounterTop", "DiningTable"),
    "Pot": ("StoveBurner", "CounterTop", "DiningTable"),
    "Kettle": ("StoveBurner", "CounterTop", "DiningTable"),
    "Knife": ("CounterTop", "DiningTable", "Drawer"),
    "ButterKnife": ("CounterTop", "DiningTable", "Drawer"),
    "Fork": ("CounterTop", "DiningTable", "Drawer"),
    "Spoon": ("CounterTop", "DiningTable", "Drawer"),
    "Spatula": ("CounterTop", "DiningTable", "Drawer"),
    "Ladle": ("CounterTop", "DiningTable", "Drawer"),
    "SaltShaker": ("CounterTop", "DiningTable", "Shelf", "Cabinet"),
    "PepperShaker": ("CounterTop", "DiningTable", "Shelf", "Cabinet"),
    "DishSponge": ("CounterTop", "SinkBasin", "Drawer"),
    "WineBottle": ("CounterTop", "DiningTable", "Fridge", "Shelf"),
    "SoapBottle": ("CounterTop", "Shelf"),
    "PaperTowelRoll": ("CounterTop", "DiningTable"),
    # living room / bedroom
    "RemoteControl": ("Sofa", "ArmChair", "CoffeeTable", "SideTable", "TVStand", "Dresser", "Ottoman"),
    "KeyChain": ("CoffeeTable", "SideTable", "Dresser", "Shelf", "Desk", "Drawer", "Sofa"),
    "CreditCard": ("CoffeeTable", "SideTable", "Dresser", "Shelf", "Desk", "Drawer", "ArmChair"),
    "Watch": ("CoffeeTable", "SideTable", "Dresser", "Shelf", "Desk", "Drawer"),
    "Newspaper": ("Sofa", "ArmChair", "CoffeeTable", "SideTable", "Ottoman", "DiningTable"),
    "Statue": ("CoffeeTable", "SideTable", "Shelf", "Dresser", "TVStand", "Desk"),
    "Vase": ("CoffeeTable", "SideTable", "Shelf", "Dresser", "TVStand", "DiningTable"),
    "Box": ("CoffeeTable", "Sofa", "ArmChair", "Dresser", "Desk", "DiningTable"),
    "Laptop": ("Sofa", "CoffeeTable", "Desk", "Bed", "Dresser", "DiningTable"),
    "Pillow": ("Sofa", "ArmChair", "Bed"),
    "CellPhone": ("Sofa", "CoffeeTable", "SideTable", "Desk", "Bed", "Dresser", "Drawer"),
    "TissueBox": ("CoffeeTable", "SideTable", "Dresser", "Shelf", "Desk", "CounterTop", "Toilet"),
    "Candle": ("CoffeeTable", "SideTable", "Shelf", "CounterTop", "Toilet", "Dresser"),
    "WateringCan": ("CoffeeTable", "SideTable", "TVStand", "Shelf"),
    "AlarmClock": ("Desk", "Dresser", "SideTable", "Shelf"),
    "Book": ("Desk", "Bed", "Dresser", "SideTable", "Shelf", "CoffeeTable"),
    "CD": ("Desk", "Dresser", "SideTable", "Shelf", "Drawer"),
    "Pen": ("Desk", "Dresser", "SideTable", "Shelf", "Drawer"),
    "Pencil": ("Desk", "Dresser", "SideTable", "Shelf", "Drawer"),
    "TennisRacket": ("Bed", "Desk", "Dresser"),
    "BaseballBat": ("Bed", "Desk"),
    "BasketBall": ("Bed", "Desk", "ArmChair"),
    "TeddyBear": ("Bed", "ArmChair", "Sofa"),
    # bathroom
    "ToiletPaper": ("Toilet", "CounterTop", "Shelf", "ToiletPaperHanger", "Cabinet"),
    "SprayBottle": ("Toilet", "CounterTop", "Shelf", "Cabinet", "Cart"),
    "SoapBar": ("CounterTop", "SinkBasin", "Toilet", "Shelf", "BathtubBasin", "Cart"),
    "HandTowel": ("HandTowelHolder", "CounterTop", "Shelf"),
    "Cloth": ("CounterTop", "Shelf", "Toilet", "Cart", "Cabinet", "Bed", "Dresser"),
    "ScrubBrush": ("CounterTop", "Shelf", "Toilet"),
}

# The movable objects of each room kind (a task's population is drawn from these).
ROOM_OBJECTS: dict[str, tuple[str, ...]] = {
    KITCHEN: ("Apple", "Tomato", "Potato", "Lettuce", "Bread", "Egg", "Mug", "Cup", "Bowl", "Plate",
              "Pan", "Pot", "Kettle", "Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle",
              "SaltShaker", "PepperShaker", "DishSponge", "WineBottle", "SoapBottle", "PaperTowelRoll"),
    LIVING: ("RemoteControl", "KeyChain", "CreditCard", "Watch", "Newspaper", "Statue", "Vase", "Box",
             "Laptop", "Pillow", "CellPhone", "TissueBox", "Candle", "WateringCan", "Plate", "Bowl"),
    BEDROOM: ("AlarmClock", "Book", "CD", "CellPhone", "CreditCard", "KeyChain", "Laptop", "Pen",
              "Pencil", "Pillow", "Mug", "Bowl", "TennisRacket", "BaseballBat", "BasketBall", "Box",
              "Cloth", "TissueBox", "Watch", "Statue", "TeddyBear"),
    BATHROOM: ("ToiletPaper", "SprayBottle", "SoapBar", "SoapBottle", "HandTowel", "Cloth", "Candle",
               "DishSponge", "TissueBox", "ScrubBrush"),
}

# Receptacles a task may name as its parent_target, per room kind.
PARENTS: dict[str, tuple[str, ...]] = {
    KITCHEN: ("CounterTop", "DiningTable", "Fridge", "Microwave", "SinkBasin", "Cabinet", "Drawer",
              "Shelf", "SideTable", "GarbageCan", "StoveBurner", "CoffeeMachine"),
    LIVING: ("Sofa", "ArmChair", "CoffeeTable", "SideTable", "Dresser", "Ottoman", "TVStand", "Shelf",
             "DiningTable", "GarbageCan"),
    BEDROOM: ("Desk", "Shelf", "SideTable", "Bed", "Dresser", "ArmChair", "Drawer", "GarbageCan"),
    BATHROOM: ("Toilet", "CounterTop", "GarbageCan", "Cabinet", "Drawer", "Shelf", "BathtubBasin",
               "SinkBasin", "Cart", "ToiletPaperHanger", "HandTowelHolder"),
}

# What a parent accepts beyond its place list (ALFRED's receptacle rules, simplified).
PARENT_ONLY: dict[str, tuple[str, ...]] = {
    "ToiletPaperHanger": ("ToiletPaper",),
    "HandTowelHolder": ("HandTowel",),
    "CoffeeMachine": ("Mug",),
    "StoveBurner": ("Pan", "Pot", "Kettle"),
}
# Objects too big for small containers.
NOT_INSIDE = {"Microwave": {"Pan", "Pot", "Kettle", "Bread", "Lettuce", "Laptop", "Box", "WineBottle",
                            "PaperTowelRoll", "Ladle", "Spatula", "Knife"},
              "Drawer": {"Pan", "Pot", "Kettle", "Bread", "Lettuce", "Laptop", "Box", "WineBottle", "Pillow",
                         "Vase", "Statue", "PaperTowelRoll", "SprayBottle", "SoapBottle", "TennisRacket",
                         "BaseballBat", "BasketBall", "TeddyBear", "Plate"},
              "Cabinet": {"Laptop", "Box", "TennisRacket", "BaseballBat", "BasketBall", "TeddyBear", "Pillow"},
              "Fridge": {"Pan", "Laptop", "Box"},
              "GarbageCan": {"Laptop", "Box", "Pillow", "TennisRacket", "BaseballBat", "BasketBall",
                             "TeddyBear", "Pan", "Pot", "Kettle", "Plate", "WateringCan", "Newspaper"}}

SLICEABLE = ("Apple", "Tomato", "Potato", "Lettuce", "Bread")
KNIVES = ("Knife", "ButterKnife")
HEATABLE = ("Apple", "Tomato", "Potato", "Egg", "Mug", "Cup", "Plate", "Bread")
COOLABLE = ("Apple", "Tomato", "Potato", "Lettuce", "Egg", "Mug", "Cup", "Bowl", "Pot", "Plate", "Bread",
            "WineBottle")
CLEANABLE = {KITCHEN: ("Apple", "Tomato", "Potato", "Lettuce", "Egg", "Mug", "Cup", "Bowl", "Plate", "Pan",
                       "Pot", "Kettle", "Knife", "ButterKnife", "Fork", "Spoon", "Spatula", "Ladle"),
             BATHROOM: ("SoapBar", "Cloth", "DishSponge")}
LAMPS = ("DeskLamp", "FloorLamp")
LOOKABLE = {LIVING: ("RemoteControl", "KeyChain", "CreditCard", "Watch", "Newspaper", "Statue", "Vase",
                     "Box", "Laptop", "Pillow", "CellPhone", "TissueBox", "Candle", "WateringCan"),
            BEDROOM: ("AlarmClock", "Book", "CD", "CellPhone", "CreditCard", "KeyChain", "Laptop", "Pen",
                      "Pencil", "Pillow", "Mug", "Bowl", "TennisRacket", "BasketBall", "Box", "Cloth",
                      "Watch", "Statue")}
# Movable receptacles and what they carry (ALFRED: pick_and_place_with_movable_recep).
MRECEPS = {KITCHEN: ("Pan", "Pot", "Cup", "Plate", "Bowl", "Mug"),
           LIVING: ("Box", "Plate", "Bowl"),
           BEDROOM: ("Mug", "Bowl", "Box")}
MRECEP_CARRIES = {
    "Pan": ("Spoon", "Fork", "ButterKnife", "Spatula", "Egg", "Tomato", "Potato", "Apple", "DishSponge", "Ladle"),
    "Pot": ("Spoon", "Fork", "ButterKnife", "Spatula", "Egg", "Tomato", "Potato", "Apple", "DishSponge", "Ladle"),
    "Cup": ("Spoon", "Fork", "ButterKnife", "Pen", "Pencil"),
    "Mug": ("Spoon", "Fork", "ButterKnife", "Pen", "Pencil", "CreditCard", "Watch", "CellPhone"),
    "Plate": ("Apple", "Tomato", "Potato", "Egg", "Fork", "Spoon", "ButterKnife", "KeyChain", "CreditCard",
              "Watch", "RemoteControl", "CellPhone", "Candle"),
    "Bowl": ("Apple", "Tomato", "Potato", "Egg", "Spoon", "KeyChain", "CreditCard", "Watch", "Pen",
             "Pencil", "CellPhone", "Candle"),
    "Box": ("KeyChain", "CellPhone", "Watch", "RemoteControl", "CreditCard", "Pencil", "Pen", "Candle",
            "Vase", "Statue", "TissueBox", "CD"),
}
