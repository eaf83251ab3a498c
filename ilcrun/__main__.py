from ilcrun._main import main

main()
