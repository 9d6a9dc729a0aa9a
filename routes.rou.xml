<?xml version="1.0" encoding="UTF-8"?>

<!-- generated on 2026-12-17 07:46:59.494814 by Eclipse SUMO randomTrips.py v1.28.0
<configuration>
    <net-file value="/tmp/pytest-of-root/pytest-62/osm0/net.net.xml"/>
    <output-trip-file value="/tmp/pytest-of-root/pytest-62/osm0/pedestrian.rou.xml"/>
    <persons value="True"/>
    <prefix value="pedestrian_"/>
    <fringe-factor value="10"/>
    <seed value="44"/>
    <min-distance value="100.0"/>
    <period value="6.0"/>
</configuration>
-->

<!-- generated on 2026-12-17T07:46:59.310725+00:00 by Eclipse SUMO duarouter 1.28.0
<duarouterConfiguration xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/duarouterConfiguration.xsd">

    <input>
        <net-file value="/tmp/pytest-of-root/pytest-62/osm0/net.net.xml"/>
        <route-files value="/tmp/pytest-of-root/pytest-62/osm0/pedestrian.rou.xml"/>
    </input>

    <output>
        <output-file value="routes.rou.xml"/>
        <alternatives-output value="NUL"/>
    </output>

    <report>
        <no-warnings value="true"/>
        <ignore-errors value="true"/>
        <no-step-log value="true"/>
    </report>

</duarouterConfiguration>
-->

<routes xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xsi:noNamespaceSchemaLocation="http://sumo.dlr.de/xsd/routes_file.xsd">
    <person id="pedestrian_0" depart="0.00">
        <walk edges="-103#1 103#1 101"/>
    </person>
    <person id="pedestrian_1" depart="6.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_2" depart="12.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_3" depart="18.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_4" depart="24.00">
        <walk edges="-102 102 101 100"/>
    </person>
    <person id="pedestrian_5" depart="30.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_6" depart="36.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_7" depart="42.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_8" depart="48.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_9" depart="54.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_10" depart="60.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_11" depart="66.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_12" depart="72.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_13" depart="78.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_14" depart="84.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_15" depart="90.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_16" depart="96.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_17" depart="102.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_18" depart="108.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_19" depart="114.00">
        <walk edges="100 101"/>
    </person>
    <person id="pedestrian_20" depart="120.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_21" depart="126.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_22" depart="132.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_23" depart="138.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_24" depart="144.00">
        <walk edges="-102 -101"/>
    </person>
    <person id="pedestrian_25" depart="150.00">
        <walk edges="100 101"/>
    </person>
    <person id="pedestrian_26" depart="156.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_27" depart="162.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_28" depart="168.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_29" depart="174.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_30" depart="180.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_31" depart="186.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_32" depart="192.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_33" depart="198.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_34" depart="204.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_35" depart="210.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_36" depart="216.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_37" depart="222.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_38" depart="228.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_39" depart="234.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_40" depart="240.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_41" depart="246.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_42" depart="252.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_43" depart="258.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_44" depart="264.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_45" depart="270.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_46" depart="276.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_47" depart="282.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_48" depart="288.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_49" depart="294.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_50" depart="300.00">
        <walk edges="-102 -101"/>
    </person>
    <person id="pedestrian_51" depart="306.00">
        <walk edges="100 101"/>
    </person>
    <person id="pedestrian_52" depart="312.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_53" depart="318.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_54" depart="324.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_55" depart="330.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_56" depart="336.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_57" depart="342.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_58" depart="348.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_59" depart="354.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_60" depart="360.00">
        <walk edges="-103#1 103#1 101"/>
    </person>
    <person id="pedestrian_61" depart="366.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_62" depart="372.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_63" depart="378.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_64" depart="384.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_65" depart="390.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_66" depart="396.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_67" depart="402.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_68" depart="408.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_69" depart="414.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_70" depart="420.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_71" depart="426.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_72" depart="432.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_73" depart="438.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_74" depart="444.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_75" depart="450.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_76" depart="456.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_77" depart="462.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_78" depart="468.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_79" depart="474.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_80" depart="480.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_81" depart="486.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_82" depart="492.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_83" depart="498.00">
        <walk edges="103#0 -103#0 -103#1"/>
    </person>
    <person id="pedestrian_84" depart="504.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_85" depart="510.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_86" depart="516.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_87" depart="522.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_88" depart="528.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_89" depart="534.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_90" depart="540.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_91" depart="546.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_92" depart="552.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_93" depart="558.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_94" depart="564.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_95" depart="570.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_96" depart="576.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_97" depart="582.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_98" depart="588.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_99" depart="594.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_100" depart="600.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_101" depart="606.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_102" depart="612.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_103" depart="618.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_104" depart="624.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_105" depart="630.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_106" depart="636.00">
        <walk edges="-100 -101 103#0"/>
    </person>
    <person id="pedestrian_107" depart="642.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_108" depart="648.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_109" depart="654.00">
        <walk edges="-103#1 -101"/>
    </person>
    <person id="pedestrian_110" depart="660.00">
        <walk edges="103#0 101"/>
    </person>
    <person id="pedestrian_111" depart="666.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_112" depart="672.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_113" depart="678.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_114" depart="684.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_115" depart="690.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_116" depart="696.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_117" depart="702.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_118" depart="708.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_119" depart="714.00">
        <walk edges="103#0 101"/>
    </person>
    <person id="pedestrian_120" depart="720.00">
        <walk edges="-102 102 101 100"/>
    </person>
    <person id="pedestrian_121" depart="726.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_122" depart="732.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_123" depart="738.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_124" depart="744.00">
        <walk edges="-100 -101 -102"/>
    </person>
    <person id="pedestrian_125" depart="750.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_126" depart="756.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_127" depart="762.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_128" depart="768.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_129" depart="774.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_130" depart="780.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_131" depart="786.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_132" depart="792.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_133" depart="798.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_134" depart="804.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_135" depart="810.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_136" depart="816.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_137" depart="822.00">
        <walk edges="-103#1 -101"/>
    </person>
    <person id="pedestrian_138" depart="828.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_139" depart="834.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_140" depart="840.00">
        <walk edges="103#0 -103#0 -102"/>
    </person>
    <person id="pedestrian_141" depart="846.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_142" depart="852.00">
        <walk edges="103#0 -103#0 -103#1"/>
    </person>
    <person id="pedestrian_143" depart="858.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_144" depart="864.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_145" depart="870.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_146" depart="876.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_147" depart="882.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_148" depart="888.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_149" depart="894.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_150" depart="900.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_151" depart="906.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_152" depart="912.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_153" depart="918.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_154" depart="924.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_155" depart="930.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_156" depart="936.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_157" depart="942.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_158" depart="948.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_159" depart="954.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_160" depart="960.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_161" depart="966.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_162" depart="972.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_163" depart="978.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_164" depart="984.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_165" depart="990.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_166" depart="996.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_167" depart="1002.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_168" depart="1008.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_169" depart="1014.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_170" depart="1020.00">
        <walk edges="-103#1 103#1 101 100"/>
    </person>
    <person id="pedestrian_171" depart="1026.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_172" depart="1032.00">
        <walk edges="100 -100 -101"/>
    </person>
    <person id="pedestrian_173" depart="1038.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_174" depart="1044.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_175" depart="1050.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_176" depart="1056.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_177" depart="1062.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_178" depart="1068.00">
        <walk edges="-103#1 103#1 101 100"/>
    </person>
    <person id="pedestrian_179" depart="1074.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_180" depart="1080.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_181" depart="1086.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_182" depart="1092.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_183" depart="1098.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_184" depart="1104.00">
        <walk edges="103#0 101 100"/>
    </person>
    <person id="pedestrian_185" depart="1110.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_186" depart="1116.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_187" depart="1122.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_188" depart="1128.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_189" depart="1134.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_190" depart="1140.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_191" depart="1146.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_192" depart="1152.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_193" depart="1158.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_194" depart="1164.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_195" depart="1170.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_196" depart="1176.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_197" depart="1182.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_198" depart="1188.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_199" depart="1194.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_200" depart="1200.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_201" depart="1206.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_202" depart="1212.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_203" depart="1218.00">
        <walk edges="100 -100 -101"/>
    </person>
    <person id="pedestrian_204" depart="1224.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_205" depart="1230.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_206" depart="1236.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_207" depart="1242.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_208" depart="1248.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_209" depart="1254.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_210" depart="1260.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_211" depart="1266.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_212" depart="1272.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_213" depart="1278.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_214" depart="1284.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_215" depart="1290.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_216" depart="1296.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_217" depart="1302.00">
        <walk edges="-103#1 -102"/>
    </person>
    <person id="pedestrian_218" depart="1308.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_219" depart="1314.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_220" depart="1320.00">
        <walk edges="103#0 -101"/>
    </person>
    <person id="pedestrian_221" depart="1326.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_222" depart="1332.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_223" depart="1338.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_224" depart="1344.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_225" depart="1350.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_226" depart="1356.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_227" depart="1362.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_228" depart="1368.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_229" depart="1374.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_230" depart="1380.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_231" depart="1386.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_232" depart="1392.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_233" depart="1398.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_234" depart="1404.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_235" depart="1410.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_236" depart="1416.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_237" depart="1422.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_238" depart="1428.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_239" depart="1434.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_240" depart="1440.00">
        <walk edges="-102 102 101 100"/>
    </person>
    <person id="pedestrian_241" depart="1446.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_242" depart="1452.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_243" depart="1458.00">
        <walk edges="103#0 101 100"/>
    </person>
    <person id="pedestrian_244" depart="1464.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_245" depart="1470.00">
        <walk edges="103#0 101 100"/>
    </person>
    <person id="pedestrian_246" depart="1476.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_247" depart="1482.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_248" depart="1488.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_249" depart="1494.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_250" depart="1500.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_251" depart="1506.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_252" depart="1512.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_253" depart="1518.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_254" depart="1524.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_255" depart="1530.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_256" depart="1536.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_257" depart="1542.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_258" depart="1548.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_259" depart="1554.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_260" depart="1560.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_261" depart="1566.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_262" depart="1572.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_263" depart="1578.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_264" depart="1584.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_265" depart="1590.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_266" depart="1596.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_267" depart="1602.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_268" depart="1608.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_269" depart="1614.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_270" depart="1620.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_271" depart="1626.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_272" depart="1632.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_273" depart="1638.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_274" depart="1644.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_275" depart="1650.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_276" depart="1656.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_277" depart="1662.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_278" depart="1668.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_279" depart="1674.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_280" depart="1680.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_281" depart="1686.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_282" depart="1692.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_283" depart="1698.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_284" depart="1704.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_285" depart="1710.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_286" depart="1716.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_287" depart="1722.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_288" depart="1728.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_289" depart="1734.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_290" depart="1740.00">
        <walk edges="-103#1 103#1 101 100"/>
    </person>
    <person id="pedestrian_291" depart="1746.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_292" depart="1752.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_293" depart="1758.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_294" depart="1764.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_295" depart="1770.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_296" depart="1776.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_297" depart="1782.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_298" depart="1788.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_299" depart="1794.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_300" depart="1800.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_301" depart="1806.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_302" depart="1812.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_303" depart="1818.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_304" depart="1824.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_305" depart="1830.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_306" depart="1836.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_307" depart="1842.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_308" depart="1848.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_309" depart="1854.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_310" depart="1860.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_311" depart="1866.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_312" depart="1872.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_313" depart="1878.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_314" depart="1884.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_315" depart="1890.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_316" depart="1896.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_317" depart="1902.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_318" depart="1908.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_319" depart="1914.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_320" depart="1920.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_321" depart="1926.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_322" depart="1932.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_323" depart="1938.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_324" depart="1944.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_325" depart="1950.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_326" depart="1956.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_327" depart="1962.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_328" depart="1968.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_329" depart="1974.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_330" depart="1980.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_331" depart="1986.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_332" depart="1992.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_333" depart="1998.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_334" depart="2004.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_335" depart="2010.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_336" depart="2016.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_337" depart="2022.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_338" depart="2028.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_339" depart="2034.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_340" depart="2040.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_341" depart="2046.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_342" depart="2052.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_343" depart="2058.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_344" depart="2064.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_345" depart="2070.00">
        <walk edges="100 -100 -101"/>
    </person>
    <person id="pedestrian_346" depart="2076.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_347" depart="2082.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_348" depart="2088.00">
        <walk edges="-103#1 103#1 101"/>
    </person>
    <person id="pedestrian_349" depart="2094.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_350" depart="2100.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_351" depart="2106.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_352" depart="2112.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_353" depart="2118.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_354" depart="2124.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_355" depart="2130.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_356" depart="2136.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_357" depart="2142.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_358" depart="2148.00">
        <walk edges="102 103#0"/>
    </person>
    <person id="pedestrian_359" depart="2154.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_360" depart="2160.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_361" depart="2166.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_362" depart="2172.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_363" depart="2178.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_364" depart="2184.00">
        <walk edges="-102 102 101 100"/>
    </person>
    <person id="pedestrian_365" depart="2190.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_366" depart="2196.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_367" depart="2202.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_368" depart="2208.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_369" depart="2214.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_370" depart="2220.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_371" depart="2226.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_372" depart="2232.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_373" depart="2238.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_374" depart="2244.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_375" depart="2250.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_376" depart="2256.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_377" depart="2262.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_378" depart="2268.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_379" depart="2274.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_380" depart="2280.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_381" depart="2286.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_382" depart="2292.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_383" depart="2298.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_384" depart="2304.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_385" depart="2310.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_386" depart="2316.00">
        <walk edges="-103#1 103#1 101 100"/>
    </person>
    <person id="pedestrian_387" depart="2322.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_388" depart="2328.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_389" depart="2334.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_390" depart="2340.00">
        <walk edges="103#0 101 100"/>
    </person>
    <person id="pedestrian_391" depart="2346.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_392" depart="2352.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_393" depart="2358.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_394" depart="2364.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_395" depart="2370.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_396" depart="2376.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_397" depart="2382.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_398" depart="2388.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_399" depart="2394.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_400" depart="2400.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_401" depart="2406.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_402" depart="2412.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_403" depart="2418.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_404" depart="2424.00">
        <walk edges="-102 -101"/>
    </person>
    <person id="pedestrian_405" depart="2430.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_406" depart="2436.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_407" depart="2442.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_408" depart="2448.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_409" depart="2454.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_410" depart="2460.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_411" depart="2466.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_412" depart="2472.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_413" depart="2478.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_414" depart="2484.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_415" depart="2490.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_416" depart="2496.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_417" depart="2502.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_418" depart="2508.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_419" depart="2514.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_420" depart="2520.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_421" depart="2526.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_422" depart="2532.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_423" depart="2538.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_424" depart="2544.00">
        <walk edges="-103#1 -101"/>
    </person>
    <person id="pedestrian_425" depart="2550.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_426" depart="2556.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_427" depart="2562.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_428" depart="2568.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_429" depart="2574.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_430" depart="2580.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_431" depart="2586.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_432" depart="2592.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_433" depart="2598.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_434" depart="2604.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_435" depart="2610.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_436" depart="2616.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_437" depart="2622.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_438" depart="2628.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_439" depart="2634.00">
        <walk edges="103#0 101"/>
    </person>
    <person id="pedestrian_440" depart="2640.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_441" depart="2646.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_442" depart="2652.00">
        <walk edges="-103#1 103#1 101"/>
    </person>
    <person id="pedestrian_443" depart="2658.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_444" depart="2664.00">
        <walk edges="100 101"/>
    </person>
    <person id="pedestrian_445" depart="2670.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_446" depart="2676.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_447" depart="2682.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_448" depart="2688.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_449" depart="2694.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_450" depart="2700.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_451" depart="2706.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_452" depart="2712.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_453" depart="2718.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_454" depart="2724.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_455" depart="2730.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_456" depart="2736.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_457" depart="2742.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_458" depart="2748.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_459" depart="2754.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_460" depart="2760.00">
        <walk edges="100 101"/>
    </person>
    <person id="pedestrian_461" depart="2766.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_462" depart="2772.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_463" depart="2778.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_464" depart="2784.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_465" depart="2790.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_466" depart="2796.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_467" depart="2802.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_468" depart="2808.00">
        <walk edges="103#0 -103#0 -103#1"/>
    </person>
    <person id="pedestrian_469" depart="2814.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_470" depart="2820.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_471" depart="2826.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_472" depart="2832.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_473" depart="2838.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_474" depart="2844.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_475" depart="2850.00">
        <walk edges="-102 103#0"/>
    </person>
    <person id="pedestrian_476" depart="2856.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_477" depart="2862.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_478" depart="2868.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_479" depart="2874.00">
        <walk edges="100 101 -103#1"/>
    </person>
    <person id="pedestrian_480" depart="2880.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_481" depart="2886.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_482" depart="2892.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_483" depart="2898.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_484" depart="2904.00">
        <walk edges="103#0 -101"/>
    </person>
    <person id="pedestrian_485" depart="2910.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_486" depart="2916.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_487" depart="2922.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_488" depart="2928.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_489" depart="2934.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_490" depart="2940.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_491" depart="2946.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_492" depart="2952.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_493" depart="2958.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_494" depart="2964.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_495" depart="2970.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_496" depart="2976.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_497" depart="2982.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_498" depart="2988.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_499" depart="2994.00">
        <walk edges="100 -100 -101 -102"/>
    </person>
    <person id="pedestrian_500" depart="3000.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_501" depart="3006.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_502" depart="3012.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_503" depart="3018.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_504" depart="3024.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_505" depart="3030.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_506" depart="3036.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_507" depart="3042.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_508" depart="3048.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_509" depart="3054.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_510" depart="3060.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_511" depart="3066.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_512" depart="3072.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_513" depart="3078.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_514" depart="3084.00">
        <walk edges="103#1 -102"/>
    </person>
    <person id="pedestrian_515" depart="3090.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_516" depart="3096.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_517" depart="3102.00">
        <walk edges="-103#1 102"/>
    </person>
    <person id="pedestrian_518" depart="3108.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_519" depart="3114.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_520" depart="3120.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_521" depart="3126.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_522" depart="3132.00">
        <walk edges="-103#1 -101"/>
    </person>
    <person id="pedestrian_523" depart="3138.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_524" depart="3144.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_525" depart="3150.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_526" depart="3156.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_527" depart="3162.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_528" depart="3168.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_529" depart="3174.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_530" depart="3180.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_531" depart="3186.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_532" depart="3192.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_533" depart="3198.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_534" depart="3204.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_535" depart="3210.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_536" depart="3216.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_537" depart="3222.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_538" depart="3228.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_539" depart="3234.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_540" depart="3240.00">
        <walk edges="-102 102 101"/>
    </person>
    <person id="pedestrian_541" depart="3246.00">
        <walk edges="-103#1 103#0"/>
    </person>
    <person id="pedestrian_542" depart="3252.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_543" depart="3258.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_544" depart="3264.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_545" depart="3270.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_546" depart="3276.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_547" depart="3282.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_548" depart="3288.00">
        <walk edges="100 -100 -101 -103#0"/>
    </person>
    <person id="pedestrian_549" depart="3294.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_550" depart="3300.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_551" depart="3306.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_552" depart="3312.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_553" depart="3318.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_554" depart="3324.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_555" depart="3330.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_556" depart="3336.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_557" depart="3342.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_558" depart="3348.00">
        <walk edges="-103#1 -103#0"/>
    </person>
    <person id="pedestrian_559" depart="3354.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_560" depart="3360.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_561" depart="3366.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_562" depart="3372.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_563" depart="3378.00">
        <walk edges="103#0 -101 -100"/>
    </person>
    <person id="pedestrian_564" depart="3384.00">
        <walk edges="103#0 -103#0 -102"/>
    </person>
    <person id="pedestrian_565" depart="3390.00">
        <walk edges="100 101 -103#1"/>
    </person>
    <person id="pedestrian_566" depart="3396.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_567" depart="3402.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_568" depart="3408.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_569" depart="3414.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_570" depart="3420.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_571" depart="3426.00">
        <walk edges="101 -102"/>
    </person>
    <person id="pedestrian_572" depart="3432.00">
        <walk edges="103#0 103#1"/>
    </person>
    <person id="pedestrian_573" depart="3438.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_574" depart="3444.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_575" depart="3450.00">
        <walk edges="-102 102"/>
    </person>
    <person id="pedestrian_576" depart="3456.00">
        <walk edges="100 101 102"/>
    </person>
    <person id="pedestrian_577" depart="3462.00">
        <walk edges="-103#1 103#1 101"/>
    </person>
    <person id="pedestrian_578" depart="3468.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_579" depart="3474.00">
        <walk edges="100 101 103#1"/>
    </person>
    <person id="pedestrian_580" depart="3480.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_581" depart="3486.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_582" depart="3492.00">
        <walk edges="103#0 101"/>
    </person>
    <person id="pedestrian_583" depart="3498.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_584" depart="3504.00">
        <walk edges="-103#1 103#1"/>
    </person>
    <person id="pedestrian_585" depart="3510.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
    <person id="pedestrian_586" depart="3516.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_587" depart="3522.00">
        <walk edges="103#0 -103#0"/>
    </person>
    <person id="pedestrian_588" depart="3528.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_589" depart="3534.00">
        <walk edges="100 -100 -101 103#0"/>
    </person>
    <person id="pedestrian_590" depart="3540.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_591" depart="3546.00">
        <walk edges="-102 -103#0"/>
    </person>
    <person id="pedestrian_592" depart="3552.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_593" depart="3558.00">
        <walk edges="-103#1 -101 -100"/>
    </person>
    <person id="pedestrian_594" depart="3564.00">
        <walk edges="-102 -101 -100"/>
    </person>
    <person id="pedestrian_595" depart="3570.00">
        <walk edges="-102 103#0"/>
    </person>
    <person id="pedestrian_596" depart="3576.00">
        <walk edges="-102 102 103#1"/>
    </person>
    <person id="pedestrian_597" depart="3582.00">
        <walk edges="103#0 -103#0 -103#1"/>
    </person>
    <person id="pedestrian_598" depart="3588.00">
        <walk edges="100 -100"/>
    </person>
    <person id="pedestrian_599" depart="3594.00">
        <walk edges="103#0 -103#0 102"/>
    </person>
</routes>
