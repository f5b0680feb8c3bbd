from allibot.floormap.tool import main

main()
