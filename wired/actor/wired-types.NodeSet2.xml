<?xml version="1.0" encoding="utf-8"?>
<!--
  ObjectTypes of the wired information model (native dialect).
  The names and numeric ids are those of wired/contract.py; docs/information-model.md
  explains them. Discovery never depends on these types: it matches browse names only.
-->
<UANodeSet xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" xmlns:xsd="http://www.w3.org/2001/XMLSchema" xmlns:uax="http://opcfoundation.org/UA/2008/02/Types.xsd" xmlns="http://opcfoundation.org/UA/2011/03/UANodeSet.xsd" LastModified="2026-12-12T00:00:00Z">
  <NamespaceUris>
    <Uri>urn:wired:opcua:types</Uri>
  </NamespaceUris>
  <Models>
    <Model ModelUri="urn:wired:opcua:types" Version="0.1.0" PublicationDate="2026-12-12T00:00:00Z">
      <RequiredModel ModelUri="http://opcfoundation.org/UA/" Version="1.04" PublicationDate="2019-05-01T00:00:00Z" />
    </Model>
  </Models>
  <Aliases>
    <Alias Alias="Boolean">i=1</Alias>
    <Alias Alias="UInt32">i=7</Alias>
    <Alias Alias="String">i=12</Alias>
    <Alias Alias="NodeId">i=17</Alias>
    <Alias Alias="Argument">i=296</Alias>
    <Alias Alias="HasModellingRule">i=37</Alias>
    <Alias Alias="HasTypeDefinition">i=40</Alias>
    <Alias Alias="HasSubtype">i=45</Alias>
    <Alias Alias="HasProperty">i=46</Alias>
    <Alias Alias="HasComponent">i=47</Alias>
  </Aliases>
  <!-- CapabilityType: a required or provided capability instance (paper, IV.C). -->
  <UAObjectType NodeId="ns=1;i=1001" BrowseName="1:CapabilityType">
    <DisplayName>CapabilityType</DisplayName>
    <Description>A capability an actor provides or requires; its parent folder's parent is the actor.</Description>
    <References>
      <Reference ReferenceType="HasSubtype" IsForward="false">i=58</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1010</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1011</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1012</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1013</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1014</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1015</Reference>
      <Reference ReferenceType="HasComponent">ns=1;i=1016</Reference>
    </References>
  </UAObjectType>
  <UAVariable NodeId="ns=1;i=1010" BrowseName="1:Id" ParentNodeId="ns=1;i=1001" DataType="String">
    <DisplayName>Id</DisplayName>
    <Description>Host-wide unique identifier of this capability instance.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1011" BrowseName="1:Type" ParentNodeId="ns=1;i=1001" DataType="String">
    <DisplayName>Type</DisplayName>
    <Description>URI of the capability definition.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1012" BrowseName="1:Provided" ParentNodeId="ns=1;i=1001" DataType="Boolean">
    <DisplayName>Provided</DisplayName>
    <Description>True if the actor provides the capability, false if it requires it.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1013" BrowseName="1:Role" ParentNodeId="ns=1;i=1001" DataType="String">
    <DisplayName>Role</DisplayName>
    <Description>Actor-centric role label; need not be unique on the server.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=80</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1014" BrowseName="1:ImplementedBy" ParentNodeId="ns=1;i=1001" DataType="NodeId" ValueRank="1" ArrayDimensions="0">
    <DisplayName>ImplementedBy</DisplayName>
    <Description>Nodes (methods, variables, objects) that realise this capability instance.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=80</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1015" BrowseName="1:MaxWirings" ParentNodeId="ns=1;i=1001" DataType="UInt32">
    <DisplayName>MaxWirings</DisplayName>
    <Description>Most wires a provided capability serves at once; absent means unlimited.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=80</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAVariable>
  <UAObject NodeId="ns=1;i=1016" BrowseName="1:Wirings" ParentNodeId="ns=1;i=1001">
    <DisplayName>Wirings</DisplayName>
    <Description>One object of WiringType per wire of this capability.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=61</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasComponent" IsForward="false">ns=1;i=1001</Reference>
    </References>
  </UAObject>
  <!-- WiringCapabilityType: the Wiring endpoint of an actor (paper, V.B). -->
  <UAObjectType NodeId="ns=1;i=1002" BrowseName="1:WiringCapabilityType">
    <DisplayName>WiringCapabilityType</DisplayName>
    <Description>The Wiring capability (Type urn:wired:capability:wiring:1): the methods that rewire its actor.</Description>
    <References>
      <Reference ReferenceType="HasSubtype" IsForward="false">ns=1;i=1001</Reference>
      <Reference ReferenceType="HasComponent">ns=1;i=1020</Reference>
      <Reference ReferenceType="HasComponent">ns=1;i=1022</Reference>
    </References>
  </UAObjectType>
  <UAMethod NodeId="ns=1;i=1020" BrowseName="1:SetWiring" ParentNodeId="ns=1;i=1002">
    <DisplayName>SetWiring</DisplayName>
    <Description>Wires a local capability: replaces the wire of a required one, adds a consumer to a provided one.</Description>
    <References>
      <Reference ReferenceType="HasProperty">ns=1;i=1021</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasComponent" IsForward="false">ns=1;i=1002</Reference>
    </References>
  </UAMethod>
  <UAVariable NodeId="ns=1;i=1021" BrowseName="InputArguments" ParentNodeId="ns=1;i=1020" DataType="Argument" ValueRank="1" ArrayDimensions="5">
    <DisplayName>InputArguments</DisplayName>
    <Description>The input arguments of SetWiring.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1020</Reference>
    </References>
    <Value>
      <ListOfExtensionObject xmlns="http://opcfoundation.org/UA/2008/02/Types.xsd">
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>LocalCapabilityId</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>Id of the local capability to wire.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteCapabilityId</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>Id of the remote counterpart capability.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteEndpoint</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>opc.tcp URL of the server exposing the remote one.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteNodeId</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>NodeId of the remote capability node, e.g. ns=1;s=C1.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteRole</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>Informational role of the remote capability.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
      </ListOfExtensionObject>
    </Value>
  </UAVariable>
  <UAMethod NodeId="ns=1;i=1022" BrowseName="1:ClearWiring" ParentNodeId="ns=1;i=1002">
    <DisplayName>ClearWiring</DisplayName>
    <Description>Removes one wire of a local capability, or all of them when RemoteEndpoint is empty.</Description>
    <References>
      <Reference ReferenceType="HasProperty">ns=1;i=1023</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasComponent" IsForward="false">ns=1;i=1002</Reference>
    </References>
  </UAMethod>
  <UAVariable NodeId="ns=1;i=1023" BrowseName="InputArguments" ParentNodeId="ns=1;i=1022" DataType="Argument" ValueRank="1" ArrayDimensions="3">
    <DisplayName>InputArguments</DisplayName>
    <Description>The input arguments of ClearWiring.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1022</Reference>
    </References>
    <Value>
      <ListOfExtensionObject xmlns="http://opcfoundation.org/UA/2008/02/Types.xsd">
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>LocalCapabilityId</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>Id of the local capability to unwire.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteEndpoint</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>Endpoint of the wire to remove; empty removes all.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
        <ExtensionObject>
          <TypeId>
            <Identifier>i=297</Identifier>
          </TypeId>
          <Body>
            <Argument>
              <Name>RemoteNodeId</Name>
              <DataType>
                <Identifier>i=12</Identifier>
              </DataType>
              <ValueRank>-1</ValueRank>
              <ArrayDimensions />
              <Description>
                <Text>NodeId of the wire to remove; empty with an empty endpoint.</Text>
              </Description>
            </Argument>
          </Body>
        </ExtensionObject>
      </ListOfExtensionObject>
    </Value>
  </UAVariable>
  <!-- WiringType: one wire, an entry of a capability's Wirings folder (paper, V.B). -->
  <UAObjectType NodeId="ns=1;i=1003" BrowseName="1:WiringType">
    <DisplayName>WiringType</DisplayName>
    <Description>One wire from a capability to its remote counterpart.</Description>
    <References>
      <Reference ReferenceType="HasSubtype" IsForward="false">i=58</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1030</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1031</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1032</Reference>
      <Reference ReferenceType="HasProperty">ns=1;i=1033</Reference>
    </References>
  </UAObjectType>
  <UAVariable NodeId="ns=1;i=1030" BrowseName="1:RemoteCapabilityId" ParentNodeId="ns=1;i=1003" DataType="String">
    <DisplayName>RemoteCapabilityId</DisplayName>
    <Description>Id of the remote counterpart capability.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1003</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1031" BrowseName="1:RemoteEndpoint" ParentNodeId="ns=1;i=1003" DataType="String">
    <DisplayName>RemoteEndpoint</DisplayName>
    <Description>opc.tcp URL of the server exposing the remote capability.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1003</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1032" BrowseName="1:RemoteNodeId" ParentNodeId="ns=1;i=1003" DataType="String">
    <DisplayName>RemoteNodeId</DisplayName>
    <Description>NodeId of the remote capability node, e.g. ns=1;s=C1.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=78</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1003</Reference>
    </References>
  </UAVariable>
  <UAVariable NodeId="ns=1;i=1033" BrowseName="1:RemoteRole" ParentNodeId="ns=1;i=1003" DataType="String">
    <DisplayName>RemoteRole</DisplayName>
    <Description>Informational role of the remote capability.</Description>
    <References>
      <Reference ReferenceType="HasTypeDefinition">i=68</Reference>
      <Reference ReferenceType="HasModellingRule">i=80</Reference>
      <Reference ReferenceType="HasProperty" IsForward="false">ns=1;i=1003</Reference>
    </References>
  </UAVariable>
</UANodeSet>
