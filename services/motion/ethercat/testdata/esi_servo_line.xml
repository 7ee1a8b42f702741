<?xml version="1.0" encoding="ISO-8859-1"?>
<!-- Test description of a servo drive line in the ETG.2000 layout (EtherCATInfo schema 1.x):
     two revisions of one drive. The vendor, products and objects are invented for inkcell's
     tests; Profile, Dictionary, Eeprom and Image elements are there because real files carry
     them, and are not read. -->
<EtherCATInfo xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
              xsi:noNamespaceSchemaLocation="EtherCATInfo.xsd" Version="1.11">
  <Vendor>
    <Id>#x00E5A001</Id>
    <Name LcId="1033">Testbench Servo Systems</Name>
    <ImageData16x16>424D360300000000000036000000</ImageData16x16>
  </Vendor>
  <Descriptions>
    <Groups>
      <Group SortOrder="1">
        <Type>TSD Servo</Type>
        <Name LcId="1033">TSD servo drives</Name>
      </Group>
    </Groups>
    <Devices>
      <Device Physics="YY">
        <Type ProductCode="#x00000200" RevisionNo="#x00010003" CheckRevisionNo="EQ_OR_G">TSD-200</Type>
        <Name LcId="1033"><![CDATA[TSD-200 servo drive (CoE, CSP)]]></Name>
        <Name LcId="1031"><![CDATA[TSD-200 Servoverstaerker]]></Name>
        <Info>
          <StateMachine><Timeout><PreopTimeout>3000</PreopTimeout></Timeout></StateMachine>
        </Info>
        <GroupType>TSD Servo</GroupType>
        <Profile>
          <ProfileNo>402</ProfileNo>
          <AddInfo>0</AddInfo>
          <ChannelInfo ProfileNo="402"/>
          <Dictionary>
            <DataTypes>
              <DataType><Name>UINT</Name><BitSize>16</BitSize></DataType>
              <DataType><Name>DINT</Name><BitSize>32</BitSize></DataType>
            </DataTypes>
            <Objects>
              <Object>
                <Index>#x6040</Index><Name>Controlword</Name><Type>UINT</Type><BitSize>16</BitSize>
                <Flags><Access>rw</Access><PdoMapping>R</PdoMapping></Flags>
              </Object>
            </Objects>
          </Dictionary>
        </Profile>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Fmmu>MBoxState</Fmmu>
        <Sm DefaultSize="256" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm DefaultSize="256" StartAddress="#x1400" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1800" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1C00" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Fixed="0" Mandatory="1" Sm="2">
          <Index>#x1600</Index>
          <Name>Receive PDO 1 (CSP)</Name>
          <Exclude>#x1601</Exclude>
          <Entry>
            <Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen>
            <Name>Controlword</Name><DataType>UINT</DataType>
          </Entry>
          <Entry>
            <Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen>
            <Name>Target position</Name><DataType>DINT</DataType>
          </Entry>
        </RxPdo>
        <RxPdo Fixed="1">
          <Index>#x1601</Index>
          <Name>Receive PDO 2 (alternative, not assigned)</Name>
          <Exclude>#x1600</Exclude>
          <Entry>
            <Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen>
            <Name>Controlword</Name><DataType>UINT</DataType>
          </Entry>
        </RxPdo>
        <TxPdo Fixed="0" Mandatory="1" Sm="3">
          <Index>#x1A00</Index>
          <Name>Transmit PDO 1 (CSP)</Name>
          <Entry>
            <Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen>
            <Name>Statusword</Name><DataType>UINT</DataType>
          </Entry>
          <Entry>
            <Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen>
            <Name>Position actual value</Name><DataType>DINT</DataType>
          </Entry>
          <Entry>
            <Index>#x60F4</Index><SubIndex>0</SubIndex><BitLen>32</BitLen>
            <Name>Following error actual value</Name><DataType>DINT</DataType>
          </Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="1">
          <CoE SdoInfo="1" PdoAssign="1" PdoConfig="1" CompleteAccess="0" SegmentedSdo="1"/>
        </Mailbox>
        <Dc>
          <OpMode>
            <Name>DC</Name>
            <Desc>DC synchronous (SYNC0)</Desc>
            <AssignActivate>#x0300</AssignActivate>
            <CycleTimeSync0 Factor="1">0</CycleTimeSync0>
            <ShiftTimeSync0>0</ShiftTimeSync0>
          </OpMode>
          <OpMode>
            <Name>FreeRun</Name>
            <Desc>Free run</Desc>
            <AssignActivate>#x0000</AssignActivate>
          </OpMode>
        </Dc>
        <Eeprom>
          <ByteSize>2048</ByteSize>
          <ConfigData>0C0E00CC8813000000000000</ConfigData>
        </Eeprom>
        <ImageData16x14>424D3603000000000000</ImageData16x14>
      </Device>
      <Device Physics="YY">
        <Type ProductCode="#x00000200" RevisionNo="#x00010004">TSD-200</Type>
        <Name LcId="1033"><![CDATA[TSD-200 servo drive rev. 4 (SYNC0 + SYNC1)]]></Name>
        <GroupType>TSD Servo</GroupType>
        <Profile><ProfileNo>402</ProfileNo></Profile>
        <Fmmu>Outputs</Fmmu>
        <Fmmu>Inputs</Fmmu>
        <Fmmu>MBoxState</Fmmu>
        <Sm DefaultSize="256" StartAddress="#x1000" ControlByte="#x26" Enable="1">MBoxOut</Sm>
        <Sm DefaultSize="256" StartAddress="#x1400" ControlByte="#x22" Enable="1">MBoxIn</Sm>
        <Sm StartAddress="#x1800" ControlByte="#x64" Enable="1">Outputs</Sm>
        <Sm StartAddress="#x1C00" ControlByte="#x20" Enable="1">Inputs</Sm>
        <RxPdo Fixed="1" Mandatory="1" Sm="2">
          <Index>#x1600</Index>
          <Name>Receive PDO 1</Name>
          <Entry><Index>#x6040</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Controlword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x607A</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Target position</Name><DataType>DINT</DataType></Entry>
        </RxPdo>
        <TxPdo Fixed="1" Mandatory="1" Sm="3">
          <Index>#x1A00</Index>
          <Name>Transmit PDO 1</Name>
          <Entry><Index>#x6041</Index><SubIndex>0</SubIndex><BitLen>16</BitLen><Name>Statusword</Name><DataType>UINT</DataType></Entry>
          <Entry><Index>#x6064</Index><SubIndex>0</SubIndex><BitLen>32</BitLen><Name>Position actual value</Name><DataType>DINT</DataType></Entry>
        </TxPdo>
        <Mailbox DataLinkLayer="1">
          <CoE SdoInfo="1" PdoAssign="0" PdoConfig="0"/>
        </Mailbox>
        <Dc>
          <OpMode>
            <Name>DC</Name>
            <Desc>DC synchronous (SYNC0 and SYNC1)</Desc>
            <AssignActivate>#x0700</AssignActivate>
            <CycleTimeSync0 Factor="1">0</CycleTimeSync0>
            <ShiftTimeSync0>0</ShiftTimeSync0>
            <CycleTimeSync1 Factor="1">0</CycleTimeSync1>
            <ShiftTimeSync1>0</ShiftTimeSync1>
          </OpMode>
        </Dc>
      </Device>
    </Devices>
  </Descriptions>
</EtherCATInfo>
